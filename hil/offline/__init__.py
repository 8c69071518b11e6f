"""Work on recorded logs: episodes replayed and judged, logs as transitions, Q-tables
retrained from them, the wire re-decoded, and the exports (CAN, .npz, JSON)."""
