"""Task functions behind the entry points: train (one curriculum stage), evaluate."""
