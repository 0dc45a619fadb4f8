//! The ensemble of environment-conditioned neural networks (ENN): layers, training, weighting, model files
