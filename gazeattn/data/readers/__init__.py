"""Readers of the driver-attention data sets as they ship (docs/datasets.md), one file each, all turning their data
set into `gazeattn.data.episodes.Episode`s for the one gaze cache: DReyeVR (`dreyevr`), BDD-A (`bdda`),
DADA-2000 (`dada`); `media` holds what they share (videos, numbered files)."""
