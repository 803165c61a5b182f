"""Orchestration above training and evaluation: ``reproduce`` and ``evaluate`` end to end,
the output folders they write and the policies they build from method keys and checkpoints."""
