"""The operator console's widgets: one module per panel of the screen."""
