"""`wtkit` command module (train); registers its command on import."""
