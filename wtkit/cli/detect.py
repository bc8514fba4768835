"""`wtkit` command module (detect); registers its command on import."""
