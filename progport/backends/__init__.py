"""Pluggable neural and symbolic backends: grounding (concept -> mask) and action (masks -> poses)."""
