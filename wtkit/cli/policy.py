"""`wtkit` command module (policy); registers its command on import."""
