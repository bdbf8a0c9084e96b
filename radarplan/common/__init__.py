"""Services every layer may use: files, text, exit codes, interrupts, cores."""
