"""ctxtree: contextual RL policies that specialise by value-embedding cluster, on Ray."""

__version__ = "0.1.0"
