"""Analysis tools: spectra, metrics, phase portraits, Poincare maps, plots."""
