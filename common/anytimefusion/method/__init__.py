"""The method of the paper, pure functions over arrays: geometry, Stage I-II calibration,
Stage III IPM, Stage IV fusion and the tracker. No Zenoh, no files, no ground truth."""
