"""Low-level controller and model-based contact detection."""
