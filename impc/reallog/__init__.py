"""Learning from real logs: control effectiveness, held-out attitude, the replay objective."""
