# (filled in by the issues that build this layer)
