"""The paper's method: IMU denoiser, pre-integration objectives, bi-level trainer, rounds."""
