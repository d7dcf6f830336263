"""What a user looks at: renders, plots, bag playback and live progress (never JAX)."""
