"""Evaluation: the paper's metrics, tracking metrics, the comparison baselines, the offline
runner over recordings and the HTML report. The only place besides the simulator that reads
ground truth."""
