"""The committed gain sets (TOML): package data of ``marsbrake.gains``, read by ``load_gains``."""
