"""soilbin's workflow: configuration, campaigns, runners, storage, analysis and the CLI."""
