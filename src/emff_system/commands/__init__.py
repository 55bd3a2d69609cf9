"""The command line's commands, each with its parser: ``run``, ``paper``, and ``doctor``,
``complete``, ``swap`` (``campaign``: :mod:`emff_system.campaign.command`)."""
