# The pipeline services (ingest, scalar calibration, Euler estimation,
# product writer) are added here as they are built; see docs/architecture.md.
