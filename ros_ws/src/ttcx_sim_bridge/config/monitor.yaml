monitor:
  ros__parameters:
    output_dir: runs/latest   # folder for summary.json / summary.png (graphs: the run folder)
    title: ""                 # plot title
    checkpoint_every: 20      # steps between saves of monitor_state.pkl (a respawn resumes it);
                              #   0 = never
