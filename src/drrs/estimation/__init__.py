"""Online parameter estimators."""
