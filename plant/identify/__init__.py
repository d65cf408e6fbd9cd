"""Identification of mu (the plant's identifiable parameters) from a BMS trend log; see docs/plant.md."""
