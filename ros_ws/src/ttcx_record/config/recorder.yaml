recorder:
  ros__parameters:
    output: ""                 # bag folder to create; "" = bags/ttcx-<time>
    topics: ["*"]              # "*" = every TTC-X topic (ttcx_record.bag.TOPICS)
    chunk_size_bytes: 1048576  # bytes per MCAP chunk: at most one chunk is lost on a SIGKILL
    flush_every_s: 5.0         # also close a non-empty chunk after this many wall seconds
