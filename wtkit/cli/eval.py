"""`wtkit` command module (eval); registers its command on import."""
