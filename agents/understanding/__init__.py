"""The understanding step: one chat message -> a bus.request_messages.Request (issue 13)."""
