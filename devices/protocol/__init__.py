"""The wire protocol of docs/protocol.md: messages, COBS framing, CRC-16."""
