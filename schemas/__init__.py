"""mecanav message contracts: msgspec Structs and the key expressions they travel on."""
