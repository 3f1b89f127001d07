"""What the stack reports, no ROS: closed-loop figures (``metrics``), Markdown
tables and summaries (``tables``, ``summary``), plots (``plots``), progress
bars (``progress``) and the paper's figures to compare with (``paper``)."""
