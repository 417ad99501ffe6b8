"""One policy: the RLlib config a job asks for, its training loop, greedy acting, episodes."""
