"""MyoControl tests (package so module names cannot clash with other test folders)."""
