"""Release-parameter estimators: disc tracking, motion, attitude and spin fits (see docs/estimators.md)."""
