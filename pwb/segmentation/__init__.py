"""Segmentation of under-lit frames: normalisation, thresholds, blobs, sub-pixel contours."""
