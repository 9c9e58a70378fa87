"""The bounds of the studies layer, in one place (imported by the CLI at start-up: no heavy imports)."""

MAX_POINTS = 10_000
"""Default most points of a study; ``virtlab sweep --max-points N`` raises it up to :data:`MAX_POINTS_CEILING`."""

MAX_POINTS_CEILING = 1_000_000
"""Hard ceiling of ``--max-points``: each point keeps its protocol mapping in memory (about 2 kB)."""

MAX_WORKERS = 256
"""Most local worker processes (``--workers``)."""

DEFAULT_WAIT = 3600.0
"""Seconds ``--wait`` waits for a folder in use by another process when given without a value."""

MAX_WAIT = 7 * 86400.0
"""Longest ``--wait``: a week."""
