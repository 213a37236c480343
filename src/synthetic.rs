//! Seeded synthetic furnished rooms with exact ground truth (COLMAP-consistent model, per-point
//! labels, per-image label maps by ray casting): the fixture for exact tests and the demo scene.
