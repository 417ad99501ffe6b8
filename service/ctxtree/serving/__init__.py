"""The composite policy of a finished run over HTTP (Ray Serve)."""
