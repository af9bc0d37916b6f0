"""The finger model: params/finger.yaml -> scene spec (landmark-based attachments)."""
