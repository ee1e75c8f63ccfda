"""Pretraining a small open_clip CLIP here: the vision-language stand-in MaskCLIP loads like real CLIP.

``presets`` names the architectures, ``towers`` runs the image tower once for both the pooled
embedding and MaskCLIP's dense value-path map, ``losses`` holds the contrastive and region-caption
objectives and ``trainer`` the resumable loop. Batches come from the caller (the corpus lives in
``progport.pipeline.clip``), so nothing here knows files of images.
"""
