"""What every layer of Elaia GCS shares and that belongs to none of them: the root of the error tree."""
