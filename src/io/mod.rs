//! Outputs: every file is written atomically (temporary file, then rename).
