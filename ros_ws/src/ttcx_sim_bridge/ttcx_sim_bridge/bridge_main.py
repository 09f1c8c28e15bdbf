"""The ``sumo_bridge`` executable: the bridge node (``bridge_node``) on mimalloc.

The allocator is chosen before anything is imported (``ttcx_sim_bridge.allocator``: the same
command line again with mimalloc preloaded; ``TTCX_ALLOCATOR=glibc`` keeps glibc's), so the
node's own imports run once, in the process that stays.
"""


def main(args=None):
    if args is None:  # the executable; a caller in-process keeps its interpreter
        from .allocator import reexec_on_mimalloc
        reexec_on_mimalloc()
    from .bridge_node import main as node_main
    return node_main(args)
