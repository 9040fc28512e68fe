"""Controller blocks: `open-loop`, `pi`, `ts-mpc` and `ltv-mpc` (`mpc`, with its offline `terminal` design)."""
