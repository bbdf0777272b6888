"""Demo files, importers, training windows, normalisation and the LightningDataModule."""
