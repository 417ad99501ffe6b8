"""Algorithm 1: the driver, the node trial, clustering and the split rule, the stored tree, its
view and the composite policy that routes each context to its leaf."""
