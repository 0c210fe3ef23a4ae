"""Bring-up of the AEM-GA graph: the aem command, launch file and configuration."""
