"""C and MAVLink dialect written by `quadcbf generate`: never edit by hand.

The flight library (CMakeLists.txt, docs/flight-library.md) builds from this folder alone.
manifest.json lists and hashes every file; harness.generated checks them before use.
"""
