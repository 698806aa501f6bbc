"""Building blocks shared by every ACT-family policy: backbone, transformer layers, positions, ensembling."""
