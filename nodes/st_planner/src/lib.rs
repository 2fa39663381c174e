//! Spatial-temporal trajectory optimiser (MINCO quintic pieces, L-BFGS) and replanning logic.
