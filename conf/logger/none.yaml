# No logger at all (an empty dict).
