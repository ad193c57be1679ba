"""The output stage: joint states in, corrected pose records, CDR bytes and health out."""
