# A folder of clean meshes; relative paths start from the directory the command was run in.
_target_: hypermd.data.sources.FolderSource
path: ???
noisy_path: null
