"""The VooDoo tracker: body model, elastic-band joints, fusion ICP (sections III and IV)."""
