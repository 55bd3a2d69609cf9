"""Generic foundations shared by every layer: model errors, parameter declarations, compiled kernels, structured names."""
