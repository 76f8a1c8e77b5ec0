"""C and MAVLink dialect written by `quadcbf generate`: never edit by hand.

manifest.json lists and hashes every file; harness.generated checks them before use.
"""
