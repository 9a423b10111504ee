"""MCAP files of CDR messages with ``ros2msg`` schemas, one job per module (pure Python).

- :mod:`~probe_cell.mcap_io.layout`: the file layout (metadata names, the magic, sources);
- :mod:`~probe_cell.mcap_io.writer`: :class:`~probe_cell.mcap_io.writer.CdrMcapWriter`,
  ``run_metadata``;
- :mod:`~probe_cell.mcap_io.reader`: messages, metadata and attachments read back;
- :mod:`~probe_cell.mcap_io.recover`: rebuilding a file a killed writer left
  (``probe-mcap-recover``).
"""
