# Default parameters of aem_recognizer_node; launch files load this file.
aem_recognizer_node:
  ros__parameters:
    # How the shorter of two chain codes is extended before comparing: zeros | last.
    padding: zeros
    # Case-base file loaded at start-up ('' = start with an empty case base).
    case_base: ''
