"""Training runs: the batched trainer's run (`hil train`), training on a device
(`hil train --device`), and what a training leaves behind."""
