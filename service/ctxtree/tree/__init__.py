"""Algorithm 1: its loop and executors (Tune's experiment, one process), the node trial,
clustering and the split rule, the node record and the stored tree, its view and the
composite policy that routes each context to its leaf."""
