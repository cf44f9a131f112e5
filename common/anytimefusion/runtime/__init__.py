"""The service runtime over Zenoh, one concern per module: ``session`` (config, open),
``pubsub`` (inbox channels, advanced publishers and subscribers, typed decoding), ``durable``
(the store's ack path), ``liveliness``, ``health`` (status and errors), ``frame_input``,
``lockstep`` (replay flow control), ``service`` (the run loop and ``__main__``), ``settings``
and ``procinfo``."""
